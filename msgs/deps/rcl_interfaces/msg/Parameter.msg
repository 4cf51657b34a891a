# A parameter's name and value.
string name
ParameterValue value

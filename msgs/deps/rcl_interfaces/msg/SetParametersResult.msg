# Whether setting a parameter succeeded, and why not.
bool successful
string reason

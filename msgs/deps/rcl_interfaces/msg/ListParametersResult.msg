# Parameter names, and the prefixes they have.
string[] names
string[] prefixes

# What a parameter is. ROS 2 bounds both ranges to one entry
# (FloatingPointRange[<=1]); the bound is not part of the CDR encoding, so
# these are written unbounded here and the node sends at most one.
string name
uint8 type
string description
string additional_constraints
bool read_only false
bool dynamic_typing false
FloatingPointRange[] floating_point_range
IntegerRange[] integer_range

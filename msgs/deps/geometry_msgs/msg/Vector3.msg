# A 3-vector (here: a linear or angular velocity, or a translation).
float64 x
float64 y
float64 z

# Object states over time in PHYRE's featurisation: count x objects x 14 float32 values, C order.
# Per object: x/256, y/256, angle/2pi, diameter/256, one-hot shape (ball, bar, jar, sticks),
# one-hot colour (red, green, blue, purple, gray, black). The red action ball comes last.
uint32 count
uint32 objects
float32[] data

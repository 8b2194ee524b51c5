# A batch of frames as PHYRE colour codes (0 white .. 6 black), row 0 = the floor (y up).
# data holds count x height x width uint8 values in C order.
uint32 count
uint32 height
uint32 width
uint8[] data

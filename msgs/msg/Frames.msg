# A batch of frames as PHYRE colour codes (0 white .. 6 black), row 0 = the floor (y up).
# The frames are count x height x width uint8 values in C order, stored in data as `encoding` says:
#   "zstd": Zstandard frames of those bytes, one after the other (usually one; the simulator sends
#           one per action): the default, as frames are mostly white, and a batch of 650 frames
#           shrinks from 43 MB to about 100 KB in a few milliseconds. Decompress across frames.
#   "raw" or "": the bytes themselves
uint32 count
uint32 height
uint32 width
string encoding
uint8[] data

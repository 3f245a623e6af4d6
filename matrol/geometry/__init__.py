"""Rotations and poses: the ground every layer stands on, importing none of them.

`rotations` is the one SO(3) module (scalar-first quaternions, the paper's Eq. 7
orientation error, log and exp); `pose` the 7-vector poses and 4x4 transforms, and the
one crossing between the frames programs write and the poses below them."""

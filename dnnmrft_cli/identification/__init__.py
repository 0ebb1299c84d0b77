"""DNN-MRFT identification (seed section "Identification Steps").

What runs at identification time: the cycle's features, the network that picks a
class from a limit cycle.
"""

"""DNN-MRFT identification (seed section "Identification Steps").

Classes of processes, the joint cost between them, and (next) the network that picks a
class from a limit cycle.
"""

"""dnnmrft: relay-feedback (MRFT) identification and tuning of multirotor control loops.

The package follows the pipeline of the paper it implements, one subpackage per stage:
``plant`` (process models) underneath, ``mrft`` (limit cycles), ``tuning`` (optimal
gains and margins), and ``cli`` on top. Imports flow downwards only.
"""

__all__ = ["__version__"]

__version__ = "0.1.0"

"""The FMU from Python: ``build`` (`manip build`: the robot into resources/, modelDescription.xml
from the C code's variable table) and ``runner`` (an instance driven through FMPy)."""

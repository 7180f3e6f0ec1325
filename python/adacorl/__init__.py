"""adacorl: collaborative robots that model, adapt to and communicate with their human teammate.

Implements Unhelkar (MIT 2020): AMM learning (Ch. 4), ADACORL (Ch. 5) and communication
decision-making (Ch. 6). See README.md for the two commands and a short example.
"""

from .errors import (
    AdacorlError,
    InfeasibleConstraintsError,
    InternalError,
    InvalidConfigError,
    InvalidDataError,
    InvalidModelError,
    InvalidTaskError,
)

__version__ = "0.1.0"

__all__ = [
    "AdacorlError",
    "InvalidModelError",
    "InvalidDataError",
    "InvalidConfigError",
    "InfeasibleConstraintsError",
    "InvalidTaskError",
    "InternalError",
    "__version__",
]

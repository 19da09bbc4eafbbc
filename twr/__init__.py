"""twr: models, controllers and simulation of two-wheeled robots on low-traction ground.

A reproduction and extension of Jones and Stol, "Modelling and Stability
Control of Two-Wheeled Robots in Low-Traction Environments" (ACRA 2010).
"""

__version__ = "0.1.0"

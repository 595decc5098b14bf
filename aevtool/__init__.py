"""aevtool: optimal energy management of autonomous electric vehicles in cold weather.

Importing the package is cheap; CoolProp, CVXPY and matplotlib load only when used.
"""
__version__ = "0.1.0"

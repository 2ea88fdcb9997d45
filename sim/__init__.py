"""Vehicle physics, the simulated world, clocks and SITL vehicles.

Imports nothing else of this project, so every layer above can use it.
"""

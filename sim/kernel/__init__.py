"""The shared kernel: time, input validation, neighbour search and listener fan-out.

Every package (gcs, drivers, mocap, the simulators) builds on these; none of
them knows about the physics, so the pure safety and swarm cores can use them
without pulling the simulated world in.
"""

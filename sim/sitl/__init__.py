"""Software-in-the-loop vehicles: the MAVLink autopilot, the Crazyflie firmware and their shared helpers."""

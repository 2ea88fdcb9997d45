"""The Crazyflie driver: Bitcraze Crazyflies over CRTP, through cflib.

``drivers.crazyflie.driver:CrazyflieDriver`` is the ``crazyflie`` driver
kind. The modules below it: :mod:`~drivers.crazyflie.link` (the cflib
connection on the asyncio loop; the only module importing cflib),
:mod:`~drivers.crazyflie.link_health` (loss, quality and counters from the
log blocks), :mod:`~drivers.crazyflie.failures` (cflib's reasons as one-line
typed errors), :mod:`~drivers.crazyflie.options` (the mission file's
``options``), :mod:`~drivers.crazyflie.errors`.
"""

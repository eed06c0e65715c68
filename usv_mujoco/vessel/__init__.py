"""The vessel: Fossen's 3-DOF maneuvering model in MuJoCo.

Modules, bottom up: ``params`` (`VesselParams`, the presets), ``hydrodynamics`` (the
energy-consistent velocity update), ``model`` (the MJCF and compiling it for given
parameters), ``thrusters`` (thrust law and lag), ``coupling`` (hydrodynamic forcing before
every ``mj_step``), ``autopilot`` (course and speed to thrust), ``simulate`` (open-loop thrust
runs) and ``maneuvering`` (standard trials: top speed, turning circle, crash stop, zig-zag);
``native`` gives the compiled kernels MuJoCo's C ``mj_step``. The environment: ``exposure``
(windage and pontoons, what the weather acts on), ``weather`` (the wind and wave load
kernels the step adds), ``wind`` (Blendermann's loads as MSS's ``blendermann94``, gusty wind
fields), ``wave_spectra`` (MSS's ``waveSpectrum`` and ``waveDirectionalSpectrum``) and
``waves`` (sea states, wave fields and the wave loads on the hull). Importing the package
loads none of them.
"""

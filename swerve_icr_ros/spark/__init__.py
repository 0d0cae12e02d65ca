"""
REV SPARK MAX over CAN: protocol, backend, configuration, supervision, the robot's DriveIO.

Protocol and bus side:

- :mod:`~swerve_icr_ros.spark.protocol`: FRC CAN ids, the frame table and its codec;
  :mod:`~swerve_icr_ros.spark.parameter_table`: the parameters, their types and defaults.
- :mod:`~swerve_icr_ros.spark.backend`: the backend seam (what the IO asks of the bus);
  :mod:`~swerve_icr_ros.spark.spark_max`: the SPARK MAX backend on python-can.

The IO, by job:

- :mod:`~swerve_icr_ros.spark.config`: parameter tables (bus, per-module lists, constants);
  :mod:`~swerve_icr_ros.spark.parameter_writes`: the verified writes of each device.
- :mod:`~swerve_icr_ros.spark.startup`: firmware, configuration and start-up checks.
- :mod:`~swerve_icr_ros.spark.supervision`: heartbeat thread, reset detection and
  reconfiguration; :mod:`~swerve_icr_ros.spark.health`: plausibility and diagnostics.
- :mod:`~swerve_icr_ros.spark.units`: the module convention and the setpoint clamp;
  :mod:`~swerve_icr_ros.spark.drive_io`: :class:`SparkDriveIO`, the real drive hardware.
- :mod:`~swerve_icr_ros.spark.bus_load`: the bus-load estimate.

For tests and benches: :mod:`~swerve_icr_ros.spark.emulator` (emulated SPARKs on a bus,
``spark_emulator`` on the command line) and :mod:`~swerve_icr_ros.spark.emulator_model`
(one device and its motor). None of these import ROS.
"""

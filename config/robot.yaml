# swerve_icr_ros parameters: the REAL robot, four AndyMark Swerve & Steer modules, each with a
# CIM drive and a PG71 steer gearmotor on a REV SPARK MAX (brushed mode, firmware 25+).
# Load with: --ros-args --params-file config/robot.yaml
# (config/swerve.yaml stays the paper's robot for the simulation, the tests and the demo.)
#
# Every value says where it comes from. TO-MEASURE marks what only the robot can tell: measure
# it on your robot before trusting odometry or driving fast, and replace the number.
#
# Sources:
#   [AM]   AndyMark Swerve & Steer product page (andymark.com/products/swerve-and-steer):
#          4 in wheel, 6.67:1 drive reduction
#   [T100] Team 100's open robot code for these modules (AMCANSwerveModule100): wheel diameter
#          0.1016 m, drive 6.67:1 ("the measured value is 90% of that"), steering reduction
#          71 * 40 / 48 after the PG71 (its own comment calls the final stage 48/40, which
#          would be 71 * 48 / 40 = 85.2: the two disagree), MA3 absolute encoder 1:1 on the
#          steering axis
#   [PG71] AndyMark PG71 gearmotor: 71:1 planetary, about 75 rpm free at the output
#          (so about 5300 rpm at the motor), hall encoder 7 pulses per motor revolution
#   [CIM]  CIM motor: 5330 rpm free speed, 131 A stall; 40 A breaker per drive
#   [REV]  REV SPARK MAX parameter table and REVLib: smart current limit default 80 A stall /
#          20 A free (brushless only); the secondary (chop) limit is what brushed mode obeys

# One section for every node (/**), so that `-p name:=value` on the command line overrides
# the file. Geometry first: modules in base_link (REP-103: x forward, y left), in the
# paper's order m1..m4.
/**:
  ros__parameters:
    module_names: [rear_left, front_left, front_right, rear_right]
    module_x: [-0.3, 0.3, 0.3, -0.3]   # m, TO-MEASURE: steering axis positions on the frame
    module_y: [0.3, 0.3, -0.3, -0.3]   # m, TO-MEASURE
    wheel_radius: 0.0508    # m: 4 in wheel [AM][T100]; TO-MEASURE (tread wear; [T100] drove 10 % short)
    max_wheel_speed: 30.0   # rad/s = 1.52 m/s: conservative, ~36 % of the free wheel speed
                            # 5330 rpm / 6.67 = 83.7 rad/s [CIM][AM]; raise once tuned
    master_module: rear_left
    max_wheel_acceleration: 20.0  # rad/s^2 = 1.0 m/s^2 at the tread: gentle for a survey robot

    # ---- hardware (swerve_hardware): one drive (CIM) and one steer (PG71) REV SPARK MAX per
    # module. Ids and arrays are in module order (module_names above).
    start_enabled: false        # the real robot starts disabled; enable it with ~/enable
    can_interface: socketcan    # any python-can interface (virtual, pcan, slcan, ...)
    can_channel: can0           # bring it up with: ip link set can0 up type can bitrate 1000000
    can_bitrate: 1000000        # bit/s, the FRC bus rate
    update_rate: 50.0           # Hz: setpoints, joint_states and odom
    command_timeout: 0.2        # s without module_commands -> zero drive, steer held
    status_timeout: 0.2         # s of silence from a SPARK -> every drive stops, ERROR
    heartbeat_period: 0.02      # s; every SPARK disables 0.1 s after the last heartbeat [REV]
    write_timeout: 0.1          # s; the heartbeat stops if the setpoint loop stalls this long
    drive_can_ids: [1, 3, 5, 7]          # TO-MEASURE: the ids set with the REV Hardware Client
    steer_can_ids: [2, 4, 6, 8]          # TO-MEASURE
    steer_offsets: [0.0, 0.0, 0.0, 0.0]  # rad, TO-MEASURE: absolute sensor reading with the wheel forward
    drive_inverted: [false, false, false, false]  # TO-MEASURE: positive speed must roll forward
    steer_inverted: [false, false, false, false]  # TO-MEASURE: the angle must grow counter-clockwise
    drive_gear_ratio: 6.67      # encoder revolutions per wheel revolution: 6.67:1 [AM][T100] with
                                # the encoder on the CIM shaft; TO-MEASURE (roll 10 turns, count)
    steer_gear_ratio: 59.1667   # PG71 motor revolutions per steering-axis revolution:
                                # 71 * 40 / 48 [T100]; TO-MEASURE (85.2 if the stage is 48:40)
    drive_encoder_counts: 1440  # counts per encoder revolution: 4 x 360 CPR (AndyMark E4T);
                                # TO-MEASURE which encoder your modules carry
    steer_encoder_counts: 28    # PG71 hall encoder: 7 pulses x 4 edges per motor revolution [PG71]
    steer_analog_full_scale: 3.3  # V for one turn of the MA3 [T100] on the SPARK's 3.3 V analog
                                  # input; TO-MEASURE (a 5 V MA3 would need a divider)
    drive_motor_free_speed: 5330.0  # rpm [CIM]
    steer_motor_free_speed: 5330.0  # rpm: 75 rpm x 71 [PG71]
    plausibility_margin: 1.5    # a status implying 1.5 x free speed faults the device
    drive_current_limit: 40     # A: the CIM's 40 A breaker [CIM][REV]
    steer_current_limit: 20     # A: under the PG71's 22 A stall, so a jammed steer cannot cook it
    drive_ramp_time: 0.0        # s from 0 to full output on the drive loop; 0 = off
    drive_kp: 0.01              # duty per wheel rad/s of error; TO-MEASURE (tune on the robot)
    drive_ki: 0.0
    drive_kd: 0.0
    drive_kf: 0.012             # duty per wheel rad/s: 1 / 83.7 rad/s free wheel speed [CIM][AM]
    steer_kp: 1.0               # duty per rad of steer error; TO-MEASURE (tune on the robot)
    steer_ki: 0.0
    steer_kd: 0.0
    status_periods: [20, 100, 20, 20]  # ms: STATUS_0 (current), 1 (faults), 2 (encoder), 3 (analog)

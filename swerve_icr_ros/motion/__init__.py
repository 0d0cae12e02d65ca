"""
Motion planning and limiting without ROS: acceleration limit, time-optimal profile, tracking.

``limits`` keeps every commanded wheel speed within ``max_wheel_acceleration`` while the
command stays one rigid twist; ``profile`` plans the fastest reference along a state-space
polyline under the wheel speed and acceleration limits; ``tracking`` follows it with
feed-forward plus the paper's feedback (eq. 21-23); ``paths`` turns a list of poses into
state-space waypoints; ``config`` holds the motion parameters.
"""

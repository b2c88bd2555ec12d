from sim.ugv import UGV, UGVParams, UGVState, body_frame_error, duty_to_track_speed, track_speed_to_duty  # noqa: E501,F401,I001

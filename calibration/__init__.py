"""Stereo-camera and servo calibration, writing into config/.

- (the ROS camera_info file format itself is ``robot_hal.camera_info``: calibration writes it, drivers read it)
- ``board``: the chessboard target and corner detection
- ``stereo``: per-camera intrinsics, the pair's extrinsics, rectification, rejected pairs, coverage
- ``report``: left.yaml, right.yaml and a one-page PNG report
- ``synthetic``: chessboard pairs rendered with a known rig, to check the pipeline end to end
- ``capture``, ``stereo_capture``, ``sim_presenter``: pairs shot with the robot's own head (``--capture``)
- ``servo_cli``: each servo's zero, direction and range, recorded with torque off (the ticks: the backend's)
- ``cli``: ``devlearn calibrate stereo | synthetic | servos | export-sim``

The package imports robot_hal, OpenCV and PyYAML, never a backend: robots come from
``robot_hal.create_robot``, and what else a backend offers (the sim's chessboard, the serial
backend's servo calibrator) from the robot class's own tool hooks (``robot.calibration_board``,
``robot_class(name).servo_calibrator()``). Importing the package
pulls in no backend and not the learner.
"""

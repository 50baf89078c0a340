"""Stereo-camera and servo calibration, writing into config/.

- ``camera_info``: ROS camera_info YAML files <-> ``robot_hal.CameraModel`` / ``StereoCameraModel``
- ``board``: the chessboard target and corner detection
- ``stereo``: per-camera intrinsics, the pair's extrinsics, rectification, rejected pairs, coverage
- ``report``: left.yaml, right.yaml and a one-page PNG report
- ``synthetic``: chessboard pairs rendered with a known rig, to check the pipeline end to end
- ``capture``, ``stereo_capture``, ``sim_presenter``: pairs shot with the robot's own head (``--capture``)
- ``servos``, ``servo_cli``: each servo's zero, direction and range, recorded with torque off
- ``cli``: ``devlearn calibrate stereo | synthetic | servos | export-sim``

The stereo pipeline uses robot_hal and OpenCV only. What needs a robot imports its backend lazily, when
the command runs: robots through ``robot_hal.create_robot`` or the backend's loader, the sim's
chessboard hook (``backends.sim.calibration_board``), the serial bus and its calibration file format
(``backends.serial``). Importing the package pulls in no backend and not the learner.
"""

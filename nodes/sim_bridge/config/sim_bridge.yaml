# Example parameters for running the sim bridge alone (paths relative to the repository root).
sim_bridge:
  ros__parameters:
    urdf_path: urdf/affgrasp_arm.urdf            # the robot
    scene: launch_configs/scenes/knife_cake.yaml  # objects on the table; re-read by ~/reset_scene
    seed: 0                                      # 0 = the scene's nominal objects
    camera_rate_hz: 15.0                         # Hz of sim time
    real_time_factor: 1.0                        # 0 = as fast as possible
    frame_dir: out/frames
    save_frames_every_s: 0.0                     # s of sim time; 0 = off

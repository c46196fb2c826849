char_starting_location: [0.0, -0.2, -0.5]
bvh_projection_bodypart_groups:
- bvh_joint_names: [RightShoulder, RightArm, RightForeArm, RightHand, RightHandEnd, LeftShoulder, LeftArm, LeftForeArm, LeftHand, LeftHandEnd]
  method: pca
  name: Upper Limbs
- bvh_joint_names: [RightUpLeg, RightLeg, RightFoot, RightToeBase, LeftUpLeg, LeftLeg, LeftFoot, LeftToeBase]
  method: sagittal
  name: Lower Limbs
- bvh_joint_names: [Hips, Spine, Spine1, Spine2, Spine3, Neck, Head]
  method: sagittal
  name: Trunk
char_bodypart_groups:
- bvh_depth_drivers: [Hips]
  char_joints: [right_hip_b, left_hip_b, right_hip_f, left_hip_f, hip, torso, neck]
- bvh_depth_drivers: [LeftFoot]
  char_joints: [left_knee_f, left_foot_f]
- bvh_depth_drivers: [RightFoot]
  char_joints: [right_knee_f, right_foot_f]
- bvh_depth_drivers: [LeftFoot]
  char_joints: [left_knee_b, left_foot_b]
- bvh_depth_drivers: [RightFoot]
  char_joints: [right_knee_b, right_foot_b]
char_bvh_root_offset:
  bvh_projection_bodypart_group_for_offset: Lower Limbs
  bvh_joints:
  - [RightFoot, RightLeg, RightUpLeg]
  - [LeftFoot, LeftLeg, LeftUpLeg]
  char_joints:
  - [left_foot_f, left_knee_f, left_hip_f]
  - [right_foot_f, right_knee_f, right_hip_f]
  - [left_foot_b, left_knee_b, left_hip_b]
  - [right_foot_b, right_knee_b, right_hip_b]
char_joint_bvh_joints_mapping:
  left_knee_f: !!python/tuple
  - LeftUpLeg
  - LeftLeg
  left_foot_f: !!python/tuple
  - LeftLeg
  - LeftFoot
  right_knee_f: !!python/tuple
  - RightUpLeg
  - RightLeg
  right_foot_f: !!python/tuple
  - RightLeg
  - RightFoot
  left_knee_b: !!python/tuple
  - LeftUpLeg
  - LeftLeg
  left_foot_b: !!python/tuple
  - LeftLeg
  - LeftFoot
  right_knee_b: !!python/tuple
  - RightUpLeg
  - RightLeg
  right_foot_b: !!python/tuple
  - RightLeg
  - RightFoot
  neck: !!python/tuple
  - Hips
  - Neck
char_runtime_checks: []

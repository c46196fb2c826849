char_starting_location: [0.0, -0.2, -0.5]
bvh_projection_bodypart_groups:
- bvh_joint_names: [RightShoulder, RightArm, RightForeArm, RightHand, RightHandEnd, LeftShoulder, LeftArm, LeftForeArm, LeftHand, LeftHandEnd]
  method: pca
  name: Upper Limbs
- bvh_joint_names: [RightUpLeg, RightLeg, RightFoot, RightToeBase, LeftUpLeg, LeftLeg, LeftFoot, LeftToeBase]
  method: pca
  name: Lower Limbs
- bvh_joint_names: [Hips, Spine, Spine1, Spine2, Spine3, Neck, Head]
  method: frontal
  name: Trunk
char_bodypart_groups:
- bvh_depth_drivers: [Hips]
  char_joints: [hip, torso, neck, left_shoulder1, left_shoulder2, left_shoulder3, right_shoulder1, right_shoulder2, right_shoulder3, left_hip, right_hip]
- bvh_depth_drivers: [LeftHand]
  char_joints: [left_elbow1, left_hand1]
- bvh_depth_drivers: [LeftHand]
  char_joints: [left_elbow2, left_hand2]
- bvh_depth_drivers: [LeftHand]
  char_joints: [left_elbow3, left_hand3]
- bvh_depth_drivers: [RightHand]
  char_joints: [right_elbow1, right_hand1]
- bvh_depth_drivers: [RightHand]
  char_joints: [right_elbow2, right_hand2]
- bvh_depth_drivers: [RightHand]
  char_joints: [right_elbow3, right_hand3]
- bvh_depth_drivers: [LeftFoot]
  char_joints: [left_knee, left_foot]
- bvh_depth_drivers: [RightFoot]
  char_joints: [right_knee, right_foot]
char_bvh_root_offset:
  bvh_projection_bodypart_group_for_offset: Lower Limbs
  bvh_joints:
  - [RightFoot, RightLeg, RightUpLeg]
  - [LeftFoot, LeftLeg, LeftUpLeg]
  char_joints:
  - [left_foot, left_knee, left_hip]
  - [right_foot, right_knee, right_hip]
char_joint_bvh_joints_mapping:
  left_elbow1: !!python/tuple
  - LeftArm
  - LeftForeArm
  left_hand1: !!python/tuple
  - LeftForeArm
  - LeftHand
  left_elbow2: !!python/tuple
  - LeftArm
  - LeftForeArm
  left_hand2: !!python/tuple
  - LeftForeArm
  - LeftHand
  left_elbow3: !!python/tuple
  - LeftArm
  - LeftForeArm
  left_hand3: !!python/tuple
  - LeftForeArm
  - LeftHand
  right_elbow1: !!python/tuple
  - RightArm
  - RightForeArm
  right_hand1: !!python/tuple
  - RightForeArm
  - RightHand
  right_elbow2: !!python/tuple
  - RightArm
  - RightForeArm
  right_hand2: !!python/tuple
  - RightForeArm
  - RightHand
  right_elbow3: !!python/tuple
  - RightArm
  - RightForeArm
  right_hand3: !!python/tuple
  - RightForeArm
  - RightHand
  left_knee: !!python/tuple
  - LeftUpLeg
  - LeftLeg
  left_foot: !!python/tuple
  - LeftLeg
  - LeftFoot
  right_knee: !!python/tuple
  - RightUpLeg
  - RightLeg
  right_foot: !!python/tuple
  - RightLeg
  - RightFoot
  torso: !!python/tuple
  - Hips
  - Spine3
  neck: !!python/tuple
  - Hips
  - Neck
char_runtime_checks: []

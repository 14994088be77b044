"""The names ``models/arm.xml`` gives its parts: one home for every string that code looks up.

Muscle order is the paper's (1 shoulder flexor, 2 shoulder extensor, 3 elbow flexor, 4 elbow
extensor); every per-muscle array in ptl-mj uses it.
"""

MUSCLES = ("shoulder_flexor", "shoulder_extensor", "elbow_flexor", "elbow_extensor")

SHOULDER = "shoulder"  # hinge, θ1
ELBOW_UPPER, ELBOW_LOWER = "elbow_upper", "elbow_lower"  # the elbow's two hinges, θ2 = q_upper + q_lower
JOINTS = (SHOULDER, ELBOW_UPPER, ELBOW_LOWER)  # qpos/qvel order of ArmIds.qpos / ArmIds.dof
COORDINATES = (SHOULDER, "elbow")  # the joint coordinates θ1, θ2 (Physics.joint_names(): θ2 the elbow hinges' sum)
ELBOW_BISECTOR = "elbow_bisector"  # the light link between the two elbow hinges

HAND = "hand"  # site at the hand
TARGET_HAND = "target_hand"  # site at the ghost arm's hand
TARGET_UPPER_ARM, TARGET_FOREARM = "target_upper_arm", "target_forearm"  # the ghost arm's mocap bodies

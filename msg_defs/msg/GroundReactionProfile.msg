# Ground reaction on the feet in contact along a plan, sampled in time.
# A walk from rest to rest: the whole walk at the trajectory's points, one sample per foot
# on the ground (right first): one in single support, two with the same time_from_start in
# double support, each in its own sole frame (r_sole or l_sole; at an impact instant, the
# pre-impact contact). A cyclic plan: the planned half step (right stance, one sample per
# time, all in the stance sole frame).
# header.stamp: when the plan was made; header.frame_id: the walk's first stance sole frame
# (the node's stance_frame_id).
std_msgs/Header header

# Samples in non-decreasing time_from_start.
GroundReaction[] samples

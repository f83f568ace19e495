# Ground reaction on the stance foot over one half step (single support), sampled in time.
# header.stamp: when the plan was made; header.frame_id: the stance sole frame of the samples.
std_msgs/Header header

# Samples in strictly increasing time_from_start.
GroundReaction[] samples

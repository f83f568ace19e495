"""The gait library: a grid of commanded strides and the transitions between neighbours."""

"""Control layer: the algorithms alone (numpy/torch), no LeRobot: Broyden UVS, reward from demonstrations,
guided REINFORCE."""

"""What is in the room: the 18 procedural objects, the living room, the base viewpoints,
random placements, the lighting of each condition, ground truth. Describes; never renders."""

"""Where the body is: the room's floor, the avatar's bone frames."""

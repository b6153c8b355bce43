"""Where cleaned frames go besides the viewer: VR engines over OSC (:mod:`.vr`)."""

"""The live service (``skelfix serve``) and its browser/WebXR viewer; needs the ``server`` extra."""

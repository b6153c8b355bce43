"""Capture bridges: a camera SDK on one machine, frames sent to ``skelfix serve`` on another."""

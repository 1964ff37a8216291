"""Closed-loop runners that wire plant and controllers in one process."""

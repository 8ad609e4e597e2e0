"""Studies built on memjax's simulator and its derived equations of motion."""

"""The operator's inputs besides the handles: button sources (buttons), the keyboard with the one key map
(keyboard), and a USB foot pedal and gamepad through Linux evdev (devices)."""

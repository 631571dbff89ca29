"""Drawing: functions that take frames and return ``(fig, ax)``; they compute nothing."""

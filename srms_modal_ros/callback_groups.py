"""A callback group between rclpy's two: parallel, but at most ``limit`` at once."""
import threading

from rclpy.callback_groups import CallbackGroup


class BoundedCallbackGroup(CallbackGroup):
    """Callbacks of this group run in parallel, at most ``limit`` at once. With an
    executor of more threads than ``limit`` plus the node's other groups, long work
    here always leaves a thread for the others (the parameter services)."""

    def __init__(self, limit: int):
        super().__init__()
        self.limit, self.running = limit, 0
        self._lock = threading.Lock()

    def can_execute(self, entity) -> bool:
        with self._lock:
            return self.running < self.limit

    def beginning_execution(self, entity) -> bool:
        with self._lock:
            if self.running >= self.limit:
                return False
            self.running += 1
            return True

    def ending_execution(self, entity) -> None:
        with self._lock:
            self.running -= 1

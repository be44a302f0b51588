"""Bus nodes: the Node base (timers, worker queues, status) and the live nodes built on it."""

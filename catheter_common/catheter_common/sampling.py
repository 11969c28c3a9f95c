"""Subscriptions read when a node acts, not on every arrival.

A node that needs only the newest sample of a fast topic (the console at its
page's 20 Hz, the operator link at the rate it relays) should not be woken
for each of the handle's 100 samples a second: in rclpy the wake-up costs far
more than the callback. A ``Sampler`` keeps such subscriptions on a node of
its own that no executor waits on (as ``rclpy.wait_for_message`` does), so
the middleware only queues what arrives, at most the profile's depth, and
the owner takes it from its timer.
"""

import rclpy


class Sampled:
    """One sampled subscription: take its newest sample, or every one it holds."""

    def __init__(self, subscription):
        self.subscription = subscription

    def _take(self):
        taken = self.subscription.handle.take_message(self.subscription.msg_type, self.subscription.raw)
        return None if taken is None else taken[0]

    def newest(self):
        """The newest sample since the last take (older ones dropped), or None."""
        newest = None
        while (taken := self._take()) is not None:
            newest = taken
        return newest

    def each(self):
        """Every sample held since the last take, oldest first (at most the profile's depth)."""
        while (taken := self._take()) is not None:
            yield taken


class Sampler:
    """The sampled subscriptions of ``owner`` (same context and namespace)."""

    def __init__(self, owner):
        self.node = rclpy.create_node(f'{owner.get_name()}_sampler', namespace=owner.get_namespace(),
                                      context=owner.context, start_parameter_services=False,
                                      enable_rosout=False)

    def subscribe(self, message_type, topic, qos, raw=False):
        """A Sampled subscription to ``topic``; ``raw``: its samples as serialized bytes."""
        return Sampled(self.node.create_subscription(message_type, topic, lambda _: None, qos, raw=raw))

    def destroy(self):
        self.node.destroy_node()

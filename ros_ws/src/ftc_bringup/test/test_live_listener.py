"""The live view's subscription bookkeeping: a topic stays subscribed in ROS while any client
watches it, however many unsubscriptions another client's leaving reports."""
from __future__ import annotations

from types import SimpleNamespace

from ftc_bringup.live_view import _Listener


def _wanted(listener: _Listener) -> set[str]:
    return {t for t, ids in listener.subscribers.items() if ids}


def test_a_leaving_client_cannot_drop_what_another_watches():
    lst = _Listener()
    steady, leaving = SimpleNamespace(id=1), SimpleNamespace(id=2)
    js, est = SimpleNamespace(topic='/joint_states'), SimpleNamespace(topic='/estimate')
    lst.on_subscribe(leaving, js)
    lst.on_subscribe(steady, js)
    lst.on_subscribe(steady, est)
    # the SDK reports an unsubscription for the explicit one and again for the disconnect
    lst.on_unsubscribe(leaving, js)
    lst.on_unsubscribe(leaving, js)
    lst.on_unsubscribe(leaving, est)  # never subscribed there
    assert _wanted(lst) == {'/joint_states', '/estimate'} and lst.changed
    lst.on_unsubscribe(steady, js)
    assert _wanted(lst) == {'/estimate'}

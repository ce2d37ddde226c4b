"""Ground truth stays separate: no control node subscribes to ground_truth/*, so a real
sensor driver can replace the plant."""

from ros_helpers import Probe

NODES = {'speed_controller': 'speed_controller.py', 'heading_controller': 'heading_controller.py',
         'depth_controller': 'depth_controller.py', 'mission': 'mission.py'}



def test_no_control_node_reads_ground_truth(procs):
    for name, script in NODES.items():
        procs.start(name, script)
    with Probe(procs.domain_id) as probe:
        names = lambda: {n for n, ns in probe.node.get_node_names_and_namespaces()  # noqa: E731
                         if ns == '/auv'}
        assert probe.spin_for(30.0, until=lambda: set(NODES) <= names())
        probe.spin_for(1.0)
        subscribed = {}
        for name in NODES:
            topics = probe.node.get_subscriber_names_and_types_by_node(name, '/auv')
            subscribed[name] = {t for t, _ in topics}
        # They are up and subscribed to their sensors ...
        assert '/auv/sensors/compass' in subscribed['heading_controller']
        assert '/auv/sensors/pressure' in subscribed['depth_controller']
        assert '/auv/sensors/dvl' in subscribed['speed_controller']
        # ... and none of them to any ground-truth topic.
        for name, topics in subscribed.items():
            assert not [t for t in topics if 'ground_truth' in t], (name, topics)

"""Command-line helpers shared by the node entry scripts."""

DEFAULT_NAMESPACE = '/auv'


def with_default_namespace(argv, namespace=DEFAULT_NAMESPACE):
    """argv with `-r __ns:=NAMESPACE` added unless the caller remaps __ns already."""
    argv = list(argv)
    if any(a.startswith('__ns:=') for a in argv):
        return argv
    if '--ros-args' not in argv:
        argv.append('--ros-args')
    return argv + ['-r', f'__ns:={namespace}']

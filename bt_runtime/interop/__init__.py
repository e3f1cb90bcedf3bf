"""Other tools' formats and protocols: writing BehaviorTree.CPP XML, `convert`, Groot2's monitoring over ZeroMQ."""

"""The Learn tab's lessons: what each sets up, asks, runs, measures and explains (``content``) and the state machine every tab follows (``runner``)."""

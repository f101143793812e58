"""Job kinds (parameter schemas, queues) and dispatch to the Celery workers."""

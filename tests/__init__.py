"""CoralGuide's tests; ``tests.support`` holds the helpers the rooms' tests share."""

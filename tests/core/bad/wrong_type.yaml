# expect: 7:25 Wait: 'seconds' must be a number, not a string
# expect: 8:27 Retry: 'attempts' must be an integer, not a number
version: 1
root:
  Sequence:
    children:
      - Wait: {seconds: "abc"}
      - Retry: {attempts: 2.5, child: Success}

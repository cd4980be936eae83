# MIBURI gesture -> robot command. Each value is sent as the "command" object of the JSON
# message (sinks: stdout, jsonl:FILE, ros:/miburi/command); robot-sim's dispatcher reads
# "action" and the other keys. Copy this file, edit it, and pass it with --commands.
# Gestures left out are recognised but send nothing; a model of your own vocabulary takes
# its class names as keys (`none`, the no-command class, cannot be mapped). ("yes"/"no" are plain strings here:
# this loader reads YAML 1.2 booleans, only true/false.)
follow-me: {action: follow, enable: true}
stop-follow-me: {action: follow, enable: false}
pick-bag: {action: pick, object: bag}
drop-bag: {action: drop, object: bag}
bring-drink: {action: bring, object: drink}
bring-food: {action: bring, object: food}
on-the-left: {action: side, side: left}
on-the-right: {action: side, side: right}
yes: {action: confirm}
no: {action: cancel}

// Placeholder: the status page script.

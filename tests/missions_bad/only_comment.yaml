# only a comment: YAML reads this as an empty document

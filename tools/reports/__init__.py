"""Report generators: each flies or measures something and writes the numbers a docs/ page quotes."""

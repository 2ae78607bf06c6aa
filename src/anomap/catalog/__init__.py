"""The site catalog (docs/catalog.md): every inspection of every site in one database.

db.py opens a database by URL (SQLite by default, PostgreSQL by ``postgresql+psycopg://``) and
brings its schema to the newest migration; models.py is the schema; store.py the
content-addressed store of the files beside it; ingest.py adds an ``anomap inspect`` output
folder; lifecycle.py moves findings through their statuses (with the audit log) and merges or
splits assets; query.py lists, shows and exports.
"""

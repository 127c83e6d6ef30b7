"""The dashboard's page routes: HTML shells from ``frontend/templates`` whose data comes from the API."""

"""A self-contained replay page: three.js (from npm) and the plan, in one HTML file."""

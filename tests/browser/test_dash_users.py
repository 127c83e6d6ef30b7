"""Issue 47: an admin manages users and tokens from the dashboard (/users): creates a user (its first token shown
once), issues another token, revokes one, changes a role, with the role rules of ``fardp-lab token`` (the same
service functions): the last admin keeps its role, an existing name is refused. Others see no such page."""
from __future__ import annotations

import httpx
import pytest

from test_dash_outcomes import shot

pytestmark = pytest.mark.browser


def _me(dash, token: str) -> httpx.Response:
    return httpx.get(f"{dash.url}/api/v1/me", headers={"Authorization": f"Bearer {token}"})


def test_a_non_admin_sees_no_users_page(dash, page):
    dash.sign_in(page, "annotator")
    assert page.is_hidden('header nav a[href="/users"]')
    page.goto(f"{dash.url}/users")
    page.wait_for_selector("#users-root[data-ready=true]")
    assert page.is_hidden("#user-table") and "Only an admin" in page.text_content("#users-root")
    assert page.js_errors == []


def test_an_admin_creates_a_user_issues_and_revokes_tokens_and_changes_a_role(dash, page):
    dash.sign_in(page, "admin")
    assert page.is_visible('header nav a[href="/users"]')
    page.goto(f"{dash.url}/users")
    page.wait_for_selector("#users-root[data-ready=true]")
    page.fill('#user-form input[name="name"]', "bob")
    page.select_option('#user-form select[name="role"]', "annotator")
    page.click("#user-form button[type=submit]")
    page.wait_for_selector("#issued:not([hidden])")
    first = page.text_content("#issued-token")
    assert first.startswith("fardp_") and _me(dash, first).json()["role"] == "annotator"
    row = page.wait_for_selector('#user-table tr[data-name="bob"]')

    row.query_selector("input.label").fill("laptop")
    row.query_selector("button.issue").click()
    page.wait_for_function(f"() => document.getElementById('issued-token').textContent !== '{first}'")
    second = page.text_content("#issued-token")
    assert _me(dash, second).status_code == 200
    page.wait_for_function("() => document.querySelectorAll('#user-table tr[data-name=bob] li').length === 2")
    assert "laptop" in page.text_content('#user-table tr[data-name="bob"] .tokens')

    page.click('#user-table tr[data-name="bob"] li:first-child button.revoke')  # the first token
    page.wait_for_selector('#user-table tr[data-name="bob"] li[data-revoked="true"]')
    assert _me(dash, first).status_code == 401 and _me(dash, second).status_code == 200

    page.select_option('#user-table tr[data-name="bob"] select.role', "viewer")
    page.click('#user-table tr[data-name="bob"] button.change-role')
    page.wait_for_selector('#user-table tr[data-name="bob"][data-role="viewer"]')
    assert _me(dash, second).json()["role"] == "viewer"  # its tokens changed with it
    shot(page, "users")

    # the rules the CLI follows: the only admin keeps its role; an existing name is not created again
    admin_row = '#user-table tr[data-role="admin"]'
    page.select_option(f"{admin_row} select.role", "viewer")
    page.click(f"{admin_row} button.change-role")
    page.wait_for_selector(f"{admin_row} .field-error:not(:empty)")
    assert "only admin" in page.text_content(f"{admin_row} .field-error")
    assert _me(dash, dash.lab.tokens["admin"]).json()["role"] == "admin"
    page.fill('#user-form input[name="name"]', "bob")
    page.click("#user-form button[type=submit]")
    slot = page.wait_for_selector('#user-form [data-error-for="name"]:not(:empty)')
    assert "already exists" in slot.text_content()
    assert page.js_errors == []
